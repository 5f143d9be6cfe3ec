# The reference study (physics spec section 9; Capek 2014, Table 1):
# 3 gas models x 2 interactions x 3 sizes = 18 configurations on 2P/Encke,
# shapes drawn uniformly from the 36 of shapes/ (clay, fragments, gravel).
#   meteorot campaign config/table1.yaml --per-config 200 --workers 2 --out out/table1
# Configuration c runs over gas_models x interactions x sizes, sizes fastest;
# meteoroid i of configuration c draws its shape, attitude and release point
# from SeedSequence(seed, spawn_key=(c, i)). Every key is validated on load.
name: table1
description: >-
  Reference study: 2P/Encke, 3 gas models x 2 gas-surface interactions x 3 sizes,
  36 shapes, release uniform in true anomaly on the orbit weighted by the gas production rate
  (the paper's reading).
seed: 20140101
per_config: 200                  # the spec's full study is ~44,000 per configuration
comet:
  name: 2P/Encke
  radius: 3950.0                 # Rc [m]
  mass: 9.2e13                   # Mc [kg]
  perihelion_au: 0.33            # q
  semi_major_axis_au: 2.2178     # a
meteoroid:
  density: 1600.0                # rho_m [kg m^-3]
gas_models: [M2002-050, M2002-002, J1995-100]
interactions: [specular, diffuse]
sizes: [0.001, 0.01, 0.1]        # D [m]: 1 mm, 1 cm, 10 cm
shapes:
  sets: [clay, fragments, gravel]   # drawn uniformly over all 36 shapes
  directory: null                   # null: the package's shapes/
shadowing: true
release_measure: true_anomaly     # the paper's reading (README, "The reference study"); time: a physical stream
integrator: {}                   # ejection.IntegratorSettings overrides (rtol, ...)
statistics:
  bootstrap: 1000                # resamples for the error of every median
  seed: 0
batch_size: 0                    # 0: automatic (checkpoint granularity)
reference: null                  # this is the reference
