"""watchdemo: teach a robot by demonstration with a smartwatch.

Subpackages, one stage of the pipeline each (see DESIGN.md):

- :mod:`watchdemo.demos`: the watch's wire protocol, the recorder, MCAP I/O, the virtual watch,
  segmentation, retargeting and demonstration building.
- :mod:`watchdemo.pose`: rotations, arm kinematics, the virtual human and sensor model, calibration,
  the arm-pose models, their training and inference.
- :mod:`watchdemo.envs`: the MuJoCo shelf-placement model and its Gymnasium environment.
- :mod:`watchdemo.policies`: GAIL, BC and baseline learners, and their evaluation.
"""

__version__ = "0.1.0"
