"""Target links (transports) shared by the target simulator and the daemon.

``target_uri`` parses the URIs (pure); ``target_pub`` / ``target_sub`` open publishers and
subscribers per transport (UDP, Zenoh peer/client, MAVLink over UDP); ``loopback`` is the same
protocol in memory; ``zenoh_config`` builds Zenoh session configs and opens a router.
Nothing is imported here, so parsing a URI pulls in no network library.
"""
