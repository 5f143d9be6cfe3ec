#!/usr/bin/env python3
"""Where the splitting method's cost goes: the DOP853 leg to 1.3 Rc against the rest.

The first N draws per interaction (library shapes, M2002-050) flown in one
process with the default DOP853, with DOP853 to 1.3 Rc only, and with the
splitting method; prints mean core-s and steps of each, the cost per step
beyond 1.3 Rc of both methods, and the DOP853 leg's share of the new cost.

    .venv/bin/python bench/split_legs.py 0.01 10
"""
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from meteorot_ros.benchmark import baseline_cost  # noqa: E402
from meteorot_ros.cli.kernel_bench import _config  # noqa: E402
from meteorot_ros.physics.ejection import IntegratorSettings, Release, eject  # noqa: E402
from meteorot_ros.population.meteoroid import WorkerContext, draw_meteoroid  # noqa: E402

size = float(sys.argv[1])
n = int(sys.argv[2])
config = _config([size], ["diffuse", "specular"], 2014, str(REPO / "shapes"))
ctx = WorkerContext(config)
S={"dop853":IntegratorSettings(),"inner":IntegratorSettings(outer_radius=1.3),"split":IntegratorSettings(method="splitting")}
tot={k:0.0 for k in S}; steps={k:0 for k in S}
for c in range(2):
    conf=ctx.configurations[c]
    for i in range(-1,n):
        d=draw_meteoroid(config.seed,c,max(i,0),len(ctx.shapes),ctx.samplers[conf.gas]); body=ctx.body(d.shape_index,size); tab=ctx.table(body)
        for k,s in S.items():
            t=time.process_time(); st=eject(body,config.comet,ctx.gas[conf.gas],conf.interaction,Release(d.r_au,d.true_anomaly),np.array(d.attitude),settings=s,table=tab); dt=time.process_time()-t
            if i>=0: tot[k]+=dt; steps[k]+=st.steps
b=baseline_cost(ctx.body(0,0.01),ctx.table(ctx.body(0,0.01)))
m=2*n
print(f"D={size}: yardstick {b:.3f}; mean core-s dop853 {tot['dop853']/m:.4f} ({steps['dop853']/m:.0f} steps), DOP853 leg to 1.3 Rc {tot['inner']/m:.4f} ({steps['inner']/m:.0f} steps), splitting method {tot['split']/m:.4f} ({steps['split']/m:.0f} steps)")
ds=(tot['split']-tot['inner'])/(steps['split']-steps['inner']); dd=(tot['dop853']-tot['inner'])/(steps['dop853']-steps['inner'])
print(f"  beyond 1.3 Rc: DOP853 {steps['dop853']/m-steps['inner']/m:.0f} steps at {1e6*dd:.2f} us, splitting {steps['split']/m-steps['inner']/m:.0f} steps at {1e6*ds:.2f} us; share of the splitting method's cost in the DOP853 leg {tot['inner']/tot['split']:.2f}")
