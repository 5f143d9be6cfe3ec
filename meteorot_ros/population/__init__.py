"""Populations: many ejections and what they add up to.

Release points on the comet's orbit (`orbit`); Monte Carlo campaigns: their
configuration and fingerprint (`config`), campaign files (`config_file`),
one meteoroid's seeded draws and simulation (`meteoroid`), the checkpointed
results folder (`results_store`), where batches run (`executors`) and the
run loop (`campaign`); the population statistics of physics spec section 9
(`statistics`) and the xi0/beta law across sizes (`asymmetry_law`), the
labelled summaries and summary.json of a population (`summaries`), the
figures (`plots`) and a campaign's tables and fits (`report`); the error
classes of refused campaign files, folders and requests (`errors`).

May import: `meteorot_ros.physics`, `meteorot_ros.shape_library`,
`meteorot_ros.resources`, numpy, scipy, pandas/pyarrow, dask, matplotlib.
Never `meteorot_ros.bags`, `meteorot_ros.ros` or rclpy.
"""
