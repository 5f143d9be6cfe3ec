# 2P/Encke with the smaller nucleus estimate and denser meteoroids.
#   meteorot campaign config/encke_small_nucleus.yaml --out out/encke_small_nucleus
name: encke_small_nucleus
description: >-
  2P/Encke, smaller nucleus estimate (Rc = 2400 m, Mc = 5.8e13 kg), meteoroids of
  2500 kg/m^3; same orbit, gas models, interactions and sizes as the reference study.
seed: 3
per_config: 200
comet:
  name: 2P/Encke (small nucleus)
  radius: 2400.0
  mass: 5.8e13
  perihelion_au: 0.33
  semi_major_axis_au: 2.2178
meteoroid:
  density: 2500.0
gas_models: [M2002-050, M2002-002, J1995-100]
interactions: [specular, diffuse]
sizes: [0.001, 0.01, 0.1]
shapes:
  sets: [clay, fragments, gravel]
shadowing: true
statistics:
  bootstrap: 1000
  seed: 0
reference: out/table1
