"""The rig: its parameters, its MJCF model built with MjSpec, the mixer and the hover trim.

==============  ==============================================================
module          what it holds
==============  ==============================================================
``params``      :class:`Params`, the one source of every physical number
``inertia``     the body inertias chosen so I_xx, I_yy, I_zz hold at hover
``names``       MJCF names of joints, actuators, sensors, sites; axis tables
``model``       ``build_spec`` / ``build_model`` (free or travel-locked rig)
``mixer``       (V_cyc, V_coll) <-> (V_front, V_back)
``trim``        ``hover_trim`` with ``mj_inverse``
==============  ==============================================================
"""
