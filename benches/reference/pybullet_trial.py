"""The PyBullet side of the physics comparison (issue #14): VGN's protocol in
PyBullet 3.2.7 (240 Hz steps, 150 solver iterations), timed on this machine.

For each seed: a 5-object pile (boxes and cylinders of this project's sizes)
is made as VGN makes one (each object dropped from 0.2 m into a temporary box
and waited on until at rest, 1 s at most; then the box goes and the pile
settles, 2 s at most, rest below 1 cm/s), then one top-down grasp trial on
the object nearest the middle: the hand 5 cm above the grasp, down to it at
0.1 m/s in 2 mm steps (stopping at a contact) to the fingertips 2 cm below
its top or at its middle, whichever is lower, the fingers closed for 0.5 s,
then up 10 cm at 0.1 m/s; success when a finger touches something and the
fingers are not shut. Prints one JSON line: the medians of wall time and
simulated time for the settle and the trial, the means of wall time, and
the outcomes.

usage: python3 pybullet_trial.py [SEEDS]   (pip install pybullet==3.2.7)
"""

import json
import sys
import time

import numpy as np
import pybullet as pb

DT = 1.0 / 240.0
SOLVER_ITERATIONS = 150
MAX_OPENING = 0.08
FINGER_FORCE = 20.0


def step(c, n=1):
    for _ in range(n):
        pb.stepSimulation(physicsClientId=c)
    return n * DT


def wait_for_rest(c, bodies, timeout):
    """Steps in quarter seconds until every body is below 1 cm/s; simulated s."""
    t = 0.0
    while t < timeout:
        t += step(c, 60)
        speeds = [np.linalg.norm(pb.getBaseVelocity(b, physicsClientId=c)[0]) for b in bodies]
        if max(speeds, default=0.0) < 0.01:
            break
    return t


def pile(c, rng):
    """VGN's pile of 5 objects; returns the bodies and the simulated seconds."""
    walls = []
    for x, y, hx, hy in [(0.0, 0.1, 0.1, 0.005), (0.0, -0.1, 0.1, 0.005),
                         (0.1, 0.0, 0.005, 0.1), (-0.1, 0.0, 0.005, 0.1)]:
        shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[hx, hy, 0.1], physicsClientId=c)
        walls.append(pb.createMultiBody(0, shape, basePosition=[x, y, 0.1], physicsClientId=c))
    bodies, simulated = [], 0.0
    for _ in range(5):
        if rng.uniform() < 0.5:
            half = rng.uniform(0.01, 0.035, 3)
            shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half.tolist(), physicsClientId=c)
            volume = 8 * np.prod(half)
        else:
            r, h = rng.uniform(0.01, 0.035), rng.uniform(0.03, 0.12)
            shape = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=r, height=h, physicsClientId=c)
            volume = np.pi * r * r * h
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        xy = rng.uniform(-0.04, 0.04, 2)
        b = pb.createMultiBody(max(500.0 * volume, 0.01), shape, basePosition=[xy[0], xy[1], 0.2],
                               baseOrientation=q.tolist(), physicsClientId=c)
        pb.changeDynamics(b, -1, lateralFriction=0.8, physicsClientId=c)
        bodies.append(b)
        simulated += wait_for_rest(c, bodies, 1.0)
    for w in walls:
        pb.removeBody(w, physicsClientId=c)
    simulated += wait_for_rest(c, bodies, 2.0)
    return bodies, simulated


def hand(c, at):
    """A parallel-jaw hand: a palm with two fingers on prismatic joints, held by a fixed constraint."""
    palm = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.1, 0.03, 0.03], physicsClientId=c)
    finger = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.005, 0.01, 0.025], physicsClientId=c)
    body = pb.createMultiBody(
        0.5, palm, basePosition=at, baseOrientation=[1, 0, 0, 0],
        linkMasses=[0.05, 0.05], linkCollisionShapeIndices=[finger, finger],
        linkVisualShapeIndices=[-1, -1],
        linkPositions=[[0, 0, 0.055], [0, 0, 0.055]],
        linkOrientations=[[0, 0, 0, 1], [0, 0, 0, 1]],
        linkInertialFramePositions=[[0, 0, 0], [0, 0, 0]],
        linkInertialFrameOrientations=[[0, 0, 0, 1], [0, 0, 0, 1]],
        linkParentIndices=[0, 0], linkJointTypes=[pb.JOINT_PRISMATIC, pb.JOINT_PRISMATIC],
        linkJointAxis=[[1, 0, 0], [-1, 0, 0]], physicsClientId=c)
    for j in (0, 1):
        pb.resetJointState(body, j, MAX_OPENING / 2, physicsClientId=c)
    hold = pb.createConstraint(body, -1, -1, -1, pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0], at,
                               childFrameOrientation=[1, 0, 0, 0], physicsClientId=c)
    return body, hold


def fingers_to(c, body, width):
    for j in (0, 1):
        pb.setJointMotorControl2(body, j, pb.POSITION_CONTROL, targetPosition=width / 2,
                                 force=FINGER_FORCE, physicsClientId=c)


def move(c, body, hold, start, target, abort_on_contact):
    """The hand's base from start to target at 0.1 m/s in 2 mm steps; simulated s."""
    diff = np.asarray(target) - np.asarray(start)
    n = max(int(np.linalg.norm(diff) / 0.002), 1)
    simulated = 0.0
    for k in range(1, n + 1):
        at = np.asarray(start) + diff * k / n
        pb.changeConstraint(hold, at.tolist(), jointChildFrameOrientation=[1, 0, 0, 0],
                            maxForce=300, physicsClientId=c)
        simulated += step(c, int(0.002 / 0.1 / DT))
        if abort_on_contact and pb.getContactPoints(body, physicsClientId=c):
            break
    return simulated


def trial(c, bodies):
    """A top-down grasp on the object nearest the middle; (success, simulated s)."""
    target = min(bodies, key=lambda b: np.linalg.norm(pb.getBasePositionAndOrientation(b, physicsClientId=c)[0][:2]))
    (x, y, z), _ = pb.getBasePositionAndOrientation(target, physicsClientId=c)
    top = pb.getAABB(target, physicsClientId=c)[1][2]
    # Fingertips 2 cm below the top or at the middle, whichever is lower (a
    # tilted object's top is at one end); the base (palm centre) 8 cm above.
    grasp = [x, y, max(min(top - 0.02, z), 0.005) + 0.08]
    pregrasp = [grasp[0], grasp[1], grasp[2] + 0.05]
    body, hold = hand(c, pregrasp)
    fingers_to(c, body, MAX_OPENING)
    simulated = move(c, body, hold, pregrasp, grasp, True)
    fingers_to(c, body, 0.0)
    simulated += step(c, int(0.5 / DT))
    lift = [grasp[0], grasp[1], grasp[2] + 0.1]
    simulated += move(c, body, hold, grasp, lift, False)
    width = sum(pb.getJointState(body, j, physicsClientId=c)[0] for j in (0, 1))
    touching = len(pb.getContactPoints(body, physicsClientId=c)) > 0
    return touching and width > 0.1 * MAX_OPENING, simulated


def main(seeds):
    rows = []
    for seed in range(seeds):
        c = pb.connect(pb.DIRECT)
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setPhysicsEngineParameter(fixedTimeStep=DT, numSolverIterations=SOLVER_ITERATIONS,
                                     physicsClientId=c)
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        pb.createMultiBody(0, plane, physicsClientId=c)
        rng = np.random.RandomState(seed)
        t = time.perf_counter()
        bodies, settle_s = pile(c, rng)
        settle_ms = (time.perf_counter() - t) * 1e3
        t = time.perf_counter()
        success, trial_s = trial(c, bodies)
        trial_ms = (time.perf_counter() - t) * 1e3
        rows.append((settle_ms, settle_s, trial_ms, trial_s, success))
        pb.disconnect(c)
    med = lambda k: float(np.median([r[k] for r in rows]))
    mean = lambda k: float(np.mean([r[k] for r in rows]))
    print(json.dumps({
        "seeds": seeds, "settle_ms": med(0), "settle_ms_mean": mean(0),
        "settle_simulated_s": med(1), "trial_ms": med(2), "trial_ms_mean": mean(2),
        "trial_simulated_s": med(3),
        "successes": int(sum(r[4] for r in rows)),
        "pybullet": pb.getAPIVersion(),
    }))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
