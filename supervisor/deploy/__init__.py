"""Deployment beyond one box: the zenoh router, access control, sharded supervisors.

Modules: `zenoh_documents` (zenoh JSON5 config documents for routers and clients: endpoints,
TLS, user/password, lease), `router` (`fleetsafe router`), `acl` (`fleetsafe acl`),
`certificates` (a throwaway CA for tests and trials), `rendezvous` (the pure drone-to-supervisor
assignment), `membership` (live supervisors through liveliness tokens), `sharded_transport` and
`shard` (a supervisor serving only its share), `bench_scale` (`fleetsafe bench scale`).
"""
