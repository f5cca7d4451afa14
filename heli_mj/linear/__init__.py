"""Linear models: state-space records, the MuJoCo linearisation, the report's model, analysis.

==============  ==============================================================
module          what it holds
==============  ==============================================================
``statespace``  :class:`LinearModel` (named states and inputs, subsystems)
``linearize``   ``linearize``: ``mjd_transitionFD`` at the hover trim
``analytic``    the report's Appendix 1 model from :class:`~heli_mj.plant.params.Params`
``analysis``    poles, controllability, observability, modes of a linear model
==============  ==============================================================
"""
