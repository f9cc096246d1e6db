"""`ros2 launch rsc_bringup closed_loop.launch.py [scenario:=...] [seed:=...] [mode:=...] [namespace:=...]
[use_sim_time:=...] [record:=BAG] [time_mode:=lockstep|realtime]`.

Built at launch time from graphs/closed_loop.yaml (rsc_bringup.launch_description): the same
nodes, parameters, remappings, respawn and required behaviour as `./rsc graph run closed_loop`.
"""

from rsc_bringup.launch_description import generate


def generate_launch_description():
    return generate("closed_loop")
