"""The physics of one ejection: what happens to one meteoroid.

A validated rigid body (`body`), the comet (`comet`), the gas ejection models
(`gas`), the gas-surface interaction and its direction tables (`drag`), the
equations of motion and the compiled integrator (`dynamics`), the final spin
state (`spin`, `final_state`), one meteoroid end to end (`ejection`) and the
closed-form estimator (`analytic`).

May import: numpy, scipy, numba, trimesh/embreex and the standard library.
Never imports another sub-package of meteorot_ros, and never rclpy.
"""
