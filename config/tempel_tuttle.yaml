# 55P/Tempel-Tuttle (parent of the Leonids): larger, more eccentric orbit,
# smaller nucleus, fluffy meteoroids.
#   meteorot campaign config/tempel_tuttle.yaml --out out/tempel_tuttle
name: tempel_tuttle
description: >-
  55P/Tempel-Tuttle (Rc = 1800 m, Mc = 1.2e13 kg, q = 0.976 AU, a = 10.33 AU),
  meteoroids of 400 kg/m^3; same gas models, interactions and sizes as the reference study.
seed: 55
per_config: 200
comet:
  name: 55P/Tempel-Tuttle
  radius: 1800.0
  mass: 1.2e13
  perihelion_au: 0.976
  semi_major_axis_au: 10.33
meteoroid:
  density: 400.0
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
