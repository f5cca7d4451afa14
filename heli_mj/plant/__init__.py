"""The rig: its description, its parameters, its MJCF model built with MjSpec, the mixer and the hover trim.

Layering (each module imports only those above it in this table; nothing here imports :mod:`heli_mj.linear`
or :mod:`heli_mj.sim`):

==============  ==============================================================
module          what it holds
==============  ==============================================================
``names``       MJCF names of joints, actuators, sensors, sites; axis tables
``params``      :class:`Params`, the physical numbers the designs, sweeps and fits take
``mixer``       (V_cyc, V_coll) <-> (V_front, V_back)
``inertia``     the body inertias chosen so I_xx, I_yy, I_zz hold at hover
``rig``         rig files read into one :class:`~heli_mj.plant.rig.Rig` record; ``Rig.params()``
``rig_edit``    a rig file's document edited (identification's result) and written back
``mjcf``        the one MJCF builder, ``rig_spec`` (a rig into the shipped XML); locating the XML
``model``       ``build_spec`` / ``build_model`` (free or travel-locked; compiled once per plant), indices
``trim``        ``hover_trim`` with ``mj_inverse``; ``native_trim`` of any rig
``identify``    fitting parameters to a recorded run
==============  ==============================================================
"""
