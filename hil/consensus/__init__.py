"""Chapter 6: a leader and N followers, each follower a torque robot with its own event-triggered
consensus controller (docs/consensus.md).

``graph`` holds the leader-follower graph (6.1)-(6.2), ``law`` the follower's controller
(6.4)-(6.22), ``fleet`` the followers and the lockstep schedule (in-process runs and figures),
``scenario`` the fleet scenario files, ``process`` the fleet over Zenoh (``hil fleet``), and
``report`` and ``plots`` Tables 6.1-6.2 and Figures 6.2-6.10.
"""
