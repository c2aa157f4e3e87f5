"""The 3D view: the viser scene of swing, boom, arm and bucket, its geometry from the
linkage kinematics, replay of recorded runs, and the relay behind the login.
"""
