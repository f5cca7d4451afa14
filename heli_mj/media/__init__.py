"""What a person looks at: rerun recordings, offscreen videos, the model's picture.

==============  ==============================================================
module          what it holds
==============  ==============================================================
``recording``   ``record``: a run as a rerun ``.rrd`` (``send_columns``, blueprint)
``video``       ``render_video``: a run rendered offscreen to ``.mp4``
``overlay``     ``draw_overlay``: a frame's text lines on a translucent box
``picture``     the model README's picture
``gl``          the OpenGL backend (``MUJOCO_GL``): checked and probed before any work
==============  ==============================================================
"""
