"""The closed-loop simulator's wall time per simulated second: the PUMA 600 at Ts = 1 ms, 5 kg payload.

Times :func:`amfc_pin.simulate` on the plant and controller :func:`amfc_pin.study.spec.run` builds
(their construction is set up outside the timer), and checks the run is the same as ``run``'s.
"""

from __future__ import annotations

import numpy as np
import pytest

from amfc_pin.control import registry
from amfc_pin.plant.puma600 import load_puma600
from amfc_pin.plant.simulator import simulate
from amfc_pin.study.spec import RunSpec, build_controller, run

SIMULATED_S = 1.0  # [s]
TS = 1e-3  # [s]
PAYLOAD_KG = 5.0  # [kg] the paper's heaviest payload
ROUNDS = 20
WARMUP_ROUNDS = 1


@pytest.mark.parametrize("controller", registry.names())
def test_simulator(benchmark, controller: str) -> None:
    spec = RunSpec(controller, "step", PAYLOAD_KG, ts=TS, duration=SIMULATED_S)
    plant = load_puma600(spec.payload, spec.urdf)
    q0 = spec.motion().start
    substeps = spec.resolved_substeps(*spec.plant())  # RunSpec.substeps is None ("choose"); simulate takes a count
    reference = run(spec)

    def setup() -> tuple[tuple, dict]:
        return (plant, build_controller(spec), spec.duration, q0), {"ts": spec.ts, "substeps": substeps}

    benchmark.group = "simulator-puma600"
    benchmark.extra_info.update(
        benchmark="simulator",
        robot="puma600",
        n=plant.nv,
        controller=controller,
        simulated_s=SIMULATED_S,
        ts_s=TS,
        payload_kg=PAYLOAD_KG,
    )
    result = benchmark.pedantic(simulate, setup=setup, rounds=ROUNDS, warmup_rounds=WARMUP_ROUNDS)
    np.testing.assert_array_equal(result.q, reference.q)
    np.testing.assert_array_equal(result.u, reference.u)
    assert result.t[-1] == pytest.approx(SIMULATED_S, abs=TS)
    if not benchmark.disabled:
        benchmark.extra_info["real_time_factor"] = SIMULATED_S / benchmark.stats.stats.median
