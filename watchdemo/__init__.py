"""watchdemo: teach a robot by demonstration with a smartwatch.

Subpackages follow the data, each importing only from those before it (``tests/test_layout.py``
checks it):

- :mod:`watchdemo.core`: errors, rotations, arm kinematics, placement, CLI option types.
- :mod:`watchdemo.record`: the watch app's wire protocol, the recorder, session files, ``inspect``.
- :mod:`watchdemo.envs`: the MuJoCo shelf-placement model, its Gymnasium env and goal sets.
- :mod:`watchdemo.sim`: the virtual person and watch (motion, sensors, sessions with truth, UDP).
- :mod:`watchdemo.pose`: calibration, features, the arm-pose models, training, inference.
- :mod:`watchdemo.demos`: segmentation, retargeting, replay, demonstration sets.
- :mod:`watchdemo.policies`: GAIL, BC and baseline learners, run folders, evaluation.
- :mod:`watchdemo.sweep`: grids of training runs and their evaluation as Ray tasks, and their table.
- :mod:`watchdemo.quickstart`: the whole pipeline on the virtual watch.
"""

__version__ = "0.1.0"
