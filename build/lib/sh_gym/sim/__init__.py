"""The simulator: the only package in sh_gym that imports PyBullet (and only in some modules).

- `quadrotor`: airframe parameters (cited), rotor allocation, first-order motor model (numpy).
- `controller`: cascaded velocity -> attitude -> body-rate controller (no PyBullet).
- `world`: the PyBullet client of one env: scene building, forces, contacts, clearance, camera.
- `bodies`: PyBullet bodies for the scenario obstacles and the floor.
- `lidar`, `raycast`: the 3D lidar (exact numpy caster for primitives; rayTestBatch backend).

Importing this package imports nothing heavy; import the submodules you need.
"""
