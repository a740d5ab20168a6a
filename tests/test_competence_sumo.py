"""Cooperation with SUMO's drivers (DESIGN 8, issue 14), measured in real SUMO runs with the controller.

Network (netconvert): edge A, 3 lanes x 3.2 m, 1196 m, then edge B, 2 lanes; A_0 has no connection to B
(it ends: an acceleration lane), A_1 continues into B_0 and A_2 into B_1 (the geometry of
``../shared/research/cooperation_probe.py``). HDVs: Krauss, sigma 0, tau 0.5 s, minGap 2 m, 25 m/s,
platoons spaced at their equilibrium (19.5 m: bumper gap 14.5 m), too tight for the ego's gap acceptance
(its new follower would brake far harder than 4 m/s2), so the ego can merge only if drivers open a gap.

* route-needed: the ego (route A B) in A_0 level with platoon car p14 in A_1; A_2 holds a second platoon
  at 25.5 m/s (A_1 drivers cannot move over, only brake). SUMO deems the change urgent only ~615 m before
  the lane end, 11.5 s in; with the exact-zero hold and lcStrategic 10 the A_1 drivers help at once.
* discretionary: the ego in A_1 (route A B: no lane change needed) must reach A_2, which holds the
  platoon; only the lane-change-mode-512 request makes the A_2 drivers open a gap.

Each case runs twice: with the controller's requests (kernel as shipped) and with a kernel that does
not ask (no ``ask_for_gap``, lcStrategic back to 1, a 1e-12 m lateral leftover while waiting). Measured:
the first time an HDV of the target lane within 60 m behind to 25 m ahead of the ego brakes harder than
1 m/s2 before the ego's body enters that lane, and whether the ego completes the change.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.control import ControllerParameters, EgoController, LaneMission, MergeMission
from cosim.sumo.kernel import RunOptions
from cosim.sumo.libsumo_kernel import LibsumoKernel

pytestmark = pytest.mark.sumo

SPEED_M_S = 25.0          # [m/s] platoon and ego
SPACING_M = 19.5          # [m] platoon front-to-front
FIRST_M = 20.0            # [m] front of the platoon's first car
ALONGSIDE = 14            # the ego starts level with this platoon car
COUNT = 30                # cars per platoon
RUN_S = 25.0              # [s]
BRAKING_M_S2 = -1.0       # [m/s2] an HDV acceleration below this counts as braking to open a gap
NEAR_BEHIND_M, NEAR_AHEAD_M = 60.0, 25.0
LANE_WIDTH_M = 3.2        # [m]

_NODES = '<nodes><node id="n0" x="0" y="0"/><node id="n1" x="1200" y="0"/><node id="n2" x="1800" y="0"/></nodes>'
_EDGES = ('<edges><edge id="A" from="n0" to="n1" numLanes="3" speed="30" width="3.2"/>'
          '<edge id="B" from="n1" to="n2" numLanes="2" speed="30" width="3.2"/></edges>')
_CONNECTIONS = ('<connections><connection from="A" to="B" fromLane="1" toLane="0"/>'
                '<connection from="A" to="B" fromLane="2" toLane="1"/></connections>')
_TYPES = """<routes>
  <vType id="hdv" carFollowModel="Krauss" sigma="0" tau="0.5" minGap="2.0" length="5" width="1.8" accel="2.6"
         decel="4.5" emergencyDecel="9" maxSpeed="25" speedFactor="1" speedDev="0"/>
  <vType id="hdvL" carFollowModel="Krauss" sigma="0" tau="0.5" minGap="2.0" length="5" width="1.8" accel="2.6"
         decel="4.5" emergencyDecel="9" maxSpeed="25.5" speedFactor="1" speedDev="0"/>
  <vType id="egoT" carFollowModel="Krauss" sigma="0" tau="0.5" minGap="2.0" length="5" width="1.8" accel="3.0"
         decel="6.0" emergencyDecel="9" maxSpeed="55" speedFactor="1.5" speedDev="0" maxSpeedLat="10"
         lcAccelLat="100"/>
</routes>
"""


@pytest.fixture(scope="module")
def merge_road(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("merge_road")
    for name, text in (("n.nod.xml", _NODES), ("n.edg.xml", _EDGES), ("n.con.xml", _CONNECTIONS),
                       ("types.rou.xml", _TYPES)):
        (folder / name).write_text(text)
    net = folder / "net.xml"
    netconvert = Path(sys.executable).parent / "netconvert"
    subprocess.run([str(netconvert), "-n", str(folder / "n.nod.xml"), "-e", str(folder / "n.edg.xml"),
                    "-x", str(folder / "n.con.xml"), "-o", str(net), "--no-turnarounds", "true",
                    "--offset.disable-normalization", "true"], check=True, capture_output=True)
    return {"net": net, "types": folder / "types.rou.xml"}


class SilentKernel(LibsumoKernel):
    """The kernel of the old controller: it never asks, keeps SUMO's default lcStrategic and leaves a
    1e-12 m lateral command while the ego waits (what ``d_next - d_now`` left unfiltered)."""

    def take_over(self, ego_id: str, **kwargs: float) -> None:
        super().take_over(ego_id, **kwargs)
        self._require().vehicle.setParameter(ego_id, "laneChangeModel.lcStrategic", "1.0")

    def ask_for_gap(self, ego_id: str, target_lane_index: int | None, *, discretionary: bool) -> None:
        pass

    def shift_ego_laterally(self, ego_id: str, lateral_distance_m: float) -> None:
        super().shift_ego_laterally(ego_id, lateral_distance_m if lateral_distance_m != 0.0 else 1e-12)


def run_case(road: dict[str, Path], case: str, kernel: LibsumoKernel) -> tuple[float, bool, int]:
    """(first braking time [s] of a near target-lane HDV before the ego enters, change done, collisions)."""
    ego_lane, target_lane = (0, 1) if case == "route" else (1, 2)
    kernel.start(RunOptions(net_file=road["net"], route_files=(road["types"],), seed=0))
    try:
        for i in range(COUNT):
            kernel.add_vehicle(f"p{i:02d}", ["A", "B"], type_id="hdv", depart_lane_index=target_lane,
                               depart_pos_m=FIRST_M + SPACING_M * i, depart_speed_m_s=SPEED_M_S)
            if case == "route":
                kernel.add_vehicle(f"q{i:02d}", ["A", "B"], type_id="hdvL", depart_lane_index=2,
                                   depart_pos_m=FIRST_M + (5.0 + 2.0 + 0.5 * 25.5) * (i + 0.5),
                                   depart_speed_m_s=25.5)
        kernel.add_vehicle("ego", ["A", "B"], type_id="egoT", depart_lane_index=ego_lane,
                           depart_pos_m=FIRST_M + SPACING_M * ALONGSIDE, depart_speed_m_s=SPEED_M_S)
        kernel.step()
        mission = MergeMission("ego", edge_id="A") if case == "route" else LaneMission("ego", target_lane, "A")
        controller = EgoController(kernel, "quintic", ControllerParameters(), mission)
        first_braking, entered, collisions = math.inf, False, 0
        for _ in range(round(RUN_S / kernel.step_length_s)):
            ego = kernel.ego_state("ego")
            entered = entered or kernel.offset_from_lane("ego", ego_lane) + 0.5 * ego.width_m > 0.5 * LANE_WIDTH_M
            if not entered and math.isinf(first_braking):
                for n in kernel.neighbours("ego", 100.0):
                    if (n.lane_index == target_lane and n.edge_id == "A" and -NEAR_BEHIND_M <= n.rel_s_m <= NEAR_AHEAD_M
                            and n.accel_m_s2 < BRAKING_M_S2):
                        first_braking = kernel.time_s
            controller.step()
            collisions += len(kernel.collisions())
        return first_braking, controller.mission_success, collisions
    finally:
        kernel.close()


@pytest.mark.parametrize("case", ["route", "discretionary"])
def test_target_lane_drivers_open_a_gap_that_the_ego_takes(merge_road: dict[str, Path], case: str) -> None:
    braking, done, collisions = run_case(merge_road, case, LibsumoKernel())
    assert braking < 3.0, f"{case}: first braking of a target-lane driver at {braking} s"
    assert done and collisions == 0


@pytest.mark.parametrize("case", ["route", "discretionary"])
def test_without_asking_nobody_opens_a_gap_early(merge_road: dict[str, Path], case: str) -> None:
    """The control: the same run with a kernel that does not ask sees no early help (route-needed: not
    before SUMO deems the change urgent, ~11 s in; discretionary: never within the run)."""
    braking, _done, collisions = run_case(merge_road, case, SilentKernel())
    assert braking > 8.0 and collisions == 0


def test_asking_on_and_off_never_moves_the_ego_itself(merge_road: dict[str, Path]) -> None:
    """SUMO must never execute a discretionary request itself: the ego in A_1 beside the A_2 platoon asks
    for A_2 for 1 s, stops for 1 s, and so on (a mission whose target flickers), holding its lane with
    ``track``; its lateral offset stays within SUMO's 1e-4 m dead band (before the request was cancelled
    on stopping, SUMO executed it in one step: a 1.0 m jump)."""
    kernel = LibsumoKernel()
    kernel.start(RunOptions(net_file=merge_road["net"], route_files=(merge_road["types"],), seed=0))
    try:
        for i in range(COUNT):
            kernel.add_vehicle(f"p{i:02d}", ["A", "B"], type_id="hdv", depart_lane_index=2,
                               depart_pos_m=FIRST_M + SPACING_M * i, depart_speed_m_s=SPEED_M_S)
        kernel.add_vehicle("ego", ["A", "B"], type_id="egoT", depart_lane_index=1,
                           depart_pos_m=FIRST_M + SPACING_M * ALONGSIDE, depart_speed_m_s=SPEED_M_S)
        kernel.step()
        kernel.take_over("ego")
        largest = 0.0
        for k in range(100):
            asking = (k // 10) % 2 == 0
            kernel.ask_for_gap("ego", 2 if asking else None, discretionary=True)
            ego = kernel.ego_state("ego")
            kernel.track("ego", ego.distance_m + SPEED_M_S * kernel.step_length_s, 0.0, 1)
            kernel.step()
            largest = max(largest, abs(kernel.offset_from_lane("ego", 1)))
        assert largest < 1e-4
    finally:
        kernel.close()
