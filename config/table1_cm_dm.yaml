# The 1 cm and 10 cm rows of the reference study (config/table1.yaml):
# 3 gas models x 2 interactions x 2 sizes = 12 configurations on 2P/Encke.
# A 1 mm ejection costs ~2.3 core-seconds on average with kernel 4 (spin up to
# kHz), so the 1 mm rows are run separately (config/table1_mm.yaml); these 12
# took 51 min on 2 workers at 2,010 per configuration (the study of record).
#   meteorot campaign config/table1_cm_dm.yaml --per-config 2010 --workers 2 --out studies/kernel4/table1_cm_dm
# Configuration c runs over gas_models x interactions x sizes, sizes fastest;
# meteoroid i of configuration c draws its shape, attitude and release point
# from SeedSequence(seed, spawn_key=(c, i)). Every key is validated on load.
name: table1_cm_dm
description: >-
  Reference study, 1 cm and 10 cm rows: 2P/Encke, 3 gas models x 2 interactions x 2 sizes,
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
sizes: [0.01, 0.1]               # D [m]: 1 cm, 10 cm (the 1 mm rows: table1.yaml)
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
