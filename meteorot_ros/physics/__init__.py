"""The physics of one ejection: what happens to one meteoroid.

A validated rigid body (`body`), the comet (`comet`), the gas ejection models
(`gas`), the gas-surface interaction and its direction tables (`drag`, the
digest of the code that builds them in `table_digest`), the equations of
motion and the compiled DOP853 integrator (`dynamics`, with its tableau in
`dop853_tableau` and its on-disk cache kept fresh by `kernel_cache`), the
splitting integrator (`splitting`), the final spin state (`spin`,
`final_state`), one meteoroid end to end (`ejection`), the closed-form
estimator (`analytic`) and the error class of refused inputs (`errors`).

May import: numpy, scipy, numba, trimesh/embreex and the standard library.
Never imports another sub-package of meteorot_ros, and never rclpy.
"""

from . import kernel_cache as _kernel_cache

_kernel_cache.ensure_fresh()
