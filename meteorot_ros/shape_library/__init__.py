"""The shape library: meteoroid meshes on disk and how they are made.

Shape sets in folders and their manifest (`sets`), the deterministic
generator of the shipped sets (`generator`), the contact sheet
(`contact_sheet`) and analytic reference bodies for tests and benchmarks
(`reference_bodies`).

May import: `meteorot_ros.physics` (bodies, facet sums), `meteorot_ros.resources`
(where shapes/ is), numpy, scipy, trimesh, matplotlib. Never rclpy.
"""
