"""A city-day's memory: no packages × packages array anywhere on the default plan path.

At M = 20,000 packages one dense (M, M) float64 matrix needs 3.2 GB. The whole default
path (scenario → search space → Layer 1 estimate → allocation → Layer 2 → plan →
verifier) runs in a child process whose address space is capped at what it had after
its imports plus 2.5 GiB: any such matrix would raise ``MemoryError`` there.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

CHILD = textwrap.dedent(
    """
    import resource, sys
    import uavhitch as uh
    from uavhitch.solver import solve
    from uavhitch.verify import verify_plan

    def vm_bytes():
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
        raise RuntimeError("no VmSize")

    net = uh.build_network("coquimbo", n_interchanges=3, n_routes=2, seed=0, bus=False)
    uav = uh.UavParams(flight_budget=8000.0)
    scenario = uh.make_scenario(net, n_depots=2, n_packages=20000, n_uavs=10, uav=uav, seed=0)
    cap = vm_bytes() + int(2.5 * 2**30)
    resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    try:
        import numpy as np
        np.zeros((20002, 20002))  # the guard works: a dense matrix cannot be made
    except MemoryError:
        pass
    else:
        sys.exit("guard ineffective")
    solution = solve(scenario)
    assert verify_plan(solution.plan) == [], "plan does not verify"
    print(solution.plan.delivered, solution.times.nbytes)
    """
)


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs /proc and RLIMIT_AS")
def test_default_path_at_20000_packages_needs_no_dense_matrix() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", CHILD],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"},
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:] + proc.stdout[-500:]
    delivered, nbytes = (int(x) for x in proc.stdout.split())
    assert delivered == 20000
    assert nbytes == 8 * (2 * 2 + 2 * 2 * 20000)  # the estimate's blocks: K x K, K x M, M x K


DENSE_CHILD = textwrap.dedent(
    """
    import resource, sys
    import numpy as np
    import uavhitch as uh
    from uavhitch.solver import solve
    from uavhitch.verify import verify_plan

    def vm_bytes():
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
        raise RuntimeError("no VmSize")

    # every road node of the bundled city an interchange, 1,000 routes: 21,007 ride edges
    net = uh.build_network("coquimbo", n_interchanges=1226, n_routes=1000, seed=0)
    scenario = uh.make_scenario(net, n_depots=2, n_packages=60, n_uavs=5, seed=0)
    cap = vm_bytes() + 512 * 2**20
    resource.setrlimit(resource.RLIMIT_AS, (cap, cap))
    try:
        np.zeros((50, 1226, 1226))  # the guard works: 50 I x I matrices cannot be made
    except MemoryError:
        pass
    else:
        sys.exit("guard ineffective")
    solution = solve(scenario)
    assert verify_plan(solution.plan) == [], "plan does not verify"
    print(solution.plan.delivered)
    """
)


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs /proc and RLIMIT_AS")
def test_dense_transit_plans_within_half_a_gigabyte() -> None:
    """Dense transit (1,226 interchanges, 1,000 routes): the space's static bounds, the
    bucketed estimate's labels and flights on, and Layer 2 fit in 512 MiB more than the
    imports and the scenario (measured with 5 depots and 100 packages: 295 MB of address
    space; 458 MB before the flights on skipped cells)."""
    proc = subprocess.run(
        [sys.executable, "-c", DENSE_CHILD],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"},
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:] + proc.stdout[-500:]
    delivered = int(proc.stdout.split()[0])
    assert delivered == 60
