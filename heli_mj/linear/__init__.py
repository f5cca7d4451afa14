"""Linear models: state-space records, the MuJoCo linearisation, the report's model, analysis.

This package sits above :mod:`heli_mj.plant` (it takes the plant's models and parameters); nothing in
:mod:`heli_mj.plant` imports it.

==============  ==============================================================
module          what it holds
==============  ==============================================================
``statespace``  :class:`LinearModel` (named states and inputs, subsystems)
``linearize``   ``linearize``: ``mjd_transitionFD`` at the hover trim; ``native_linearization`` of any rig
``analytic``    the report's Appendix 1 model from :class:`~heli_mj.plant.params.Params`
``analysis``    poles, controllability, observability, modes of a linear model
==============  ==============================================================
"""
