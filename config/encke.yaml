# 2P/Encke as in the physics spec (sections 2-4): the same 18 configurations
# as the reference study, an independent population (its own seed). Its
# medians are compared with the xi0/beta relation fitted on out/table1.
#   meteorot campaign config/encke.yaml --out out/encke
name: encke
description: >-
  2P/Encke as in the spec (Rc = 3950 m, Mc = 9.2e13 kg, q = 0.33 AU, a = 2.2178 AU),
  meteoroids of 1600 kg/m^3; an independent replicate of the reference study.
seed: 2
per_config: 200
comet:
  name: 2P/Encke
  radius: 3950.0
  mass: 9.2e13
  perihelion_au: 0.33
  semi_major_axis_au: 2.2178
meteoroid:
  density: 1600.0
gas_models: [M2002-050, M2002-002, J1995-100]
interactions: [specular, diffuse]
sizes: [0.001, 0.01, 0.1]
shapes:
  sets: [clay, fragments, gravel]
shadowing: true
statistics:
  bootstrap: 1000
  seed: 0
reference: out/table1            # folder of the reference campaign (meteorot report)
