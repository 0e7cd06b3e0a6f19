"""Traffic: Poisson arrivals, the 10 Hz simulation (cruise, following, red lights) and the
removal of overlapping agents, on straight hand-made roads."""

from __future__ import annotations

import numpy as np

from mcstn.simulator.primitives import Ground
from mcstn.simulator.roads import Light, Polyline
from mcstn.simulator.scene import DT, Agent
from mcstn.simulator.traffic import Plan, PlanBook, poisson_times, remove_overlaps, simulate

CAR = np.array([1.8, 4.5, 1.6])


def _lane(y: float = 0.0, length: float = 600.0) -> Polyline:
    return Polyline(np.array([[0.0, y], [length, y]]))


def _car(path, s0, v, static_box=None) -> Plan:
    return Plan("Car", CAR.copy(), path, s0, 0.0, v, {}, static_box)


def test_poisson_arrivals_have_the_rate_and_stay_in_the_window():
    rng = np.random.default_rng(0)
    counts = []
    for _ in range(400):
        times = poisson_times(rng, 0.5, 20.0, start=-4.0)
        assert all(-4.0 < t < 20.0 for t in times) and times == sorted(times)
        counts.append(len(times))
    assert np.isclose(np.mean(counts), 0.5 * 24.0, rtol=0.05)
    assert poisson_times(rng, 0.0, 20.0) == []


def test_plan_book_draws_vans_at_the_given_fraction_and_no_vehicle_without_classes():
    book = PlanBook(np.random.default_rng(1), ("Car", "Van"), van_fraction=0.25)
    drawn = [book.vehicle_cls() for _ in range(2000)]
    assert np.isclose(drawn.count("Van") / len(drawn), 0.25, atol=0.03)
    assert PlanBook(np.random.default_rng(1), ("Pedestrian",), 0.25).vehicle_cls() is None
    book.add("Pedestrian", _lane(), 5.0, 0.0, 1.2, "walker")
    assert book.plans[-1].accel == 1.0 and book.plans[-1].kind == "walker"


def test_a_free_car_cruises_at_about_its_speed():
    lane = _lane()
    plans = [_car(lane, 10.0, 10.0)]
    (agent,) = simulate(plans, 200, Ground(), np.random.default_rng(0))
    assert np.all(np.isfinite(agent.boxes[:, 0]))
    assert 0.7 * 10.0 < np.median(agent.speed) < 1.2 * 10.0
    assert np.allclose(np.diff(agent.boxes[:, 0]), agent.speed[:-1] * DT)
    assert np.allclose(agent.boxes[:, 2], CAR[2] / 2) and np.allclose(agent.boxes[:, 1], 0.0)


def test_a_follower_stops_behind_a_parked_car_and_never_touches_it():
    lane = _lane()
    parked = np.array([80.0, 0.0, 0.0, *CAR, 0.0])
    plans = [_car(lane, 0.0, 12.0), _car(None, 0.0, 0.0, static_box=parked)]
    follower, standing = simulate(plans, 150, Ground(), np.random.default_rng(0))
    gap = parked[0] - follower.boxes[:, 0] - CAR[1]
    assert gap.min() > 1.0 and follower.speed[-1] < 0.1
    assert np.allclose(standing.boxes[:, 0], 80.0) and np.all(standing.speed == 0.0)


def test_a_car_waits_at_a_red_light_and_goes_on_green():
    lane = _lane()
    light = Light(t0=0.0, period=40.0, red=20.0)  # main road red for t < 21 s
    lane.stops = [(60.0, light)]
    plans = [_car(lane, 0.0, 8.0)]
    (car,) = simulate(plans, 300, Ground(), np.random.default_rng(0))
    front = car.boxes[:, 0] + CAR[1] / 2
    red = np.arange(300) * DT < 20.0
    assert front[red].max() < 60.0 and car.speed[150:200].max() < 0.1
    assert front[-1] > 100.0


def test_overlapping_agents_are_dropped_in_order():
    box = np.array([[10.0, 0.0, 0.8, *CAR, 0.0]] * 3)

    def agent(dx, dy, yaw=0.0):
        b = box.copy()
        b[:, 0] += dx
        b[:, 1] += dy
        b[:, 6] = yaw
        return Agent("Car", CAR, b, np.zeros(3), np.zeros(3))

    kept = remove_overlaps([agent(0, 0), agent(2.0, 0.5), agent(0, 2.2), agent(6.0, 0.0)])
    assert [a.boxes[0, :2].tolist() for a in kept] == [[10.0, 0.0], [10.0, 2.2], [16.0, 0.0]]
    # a car across the lane: its side 0.9 m from its centre, the first car's nose 2.25 m from
    # its centre, both grown by 0.1 m: it overlaps 3.0 m ahead, not 3.4 m ahead
    assert len(remove_overlaps([agent(0, 0), agent(3.0, 0.0, np.pi / 2)])) == 1
    assert len(remove_overlaps([agent(0, 0), agent(3.4, 0.0, np.pi / 2)])) == 2
