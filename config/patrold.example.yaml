# patrold configuration: every key with its default (docs/configuration.md explains each).
# Installed as /usr/share/doc/patrold/patrold.example.yaml; copy it to
# /etc/patrold/patrold.yaml and change what you need.
listen: "127.0.0.1:8080"
# state_dir: ./var            # default; systemd's $STATE_DIRECTORY (/var/lib/patrold) wins
database:
  file: patrol.db
  readers: 4
  busy_timeout_ms: 5000
hardware:
  mode: sim                   # sim | devices
  sim:
    scene: hardware/sim/scenes/paper_lab.json
    variant: reference          # reference | changed | relit (PUT /api/v1/sim/world switches it)
    seed: 1                     # sensor noise and odometry drift
api:
  io_threads: 2
  allow_anonymous_loopback: true
  # web_root: /usr/share/patrold/web  # default: the installed dashboard, else the build's; "" serves none
  tls:
    certificate: ""
    key: ""
  max_body_bytes: 1048576
  max_header_bytes: 8192
  read_timeout_ms: 10000
  idle_timeout_ms: 30000
  websocket:
    max_message_bytes: 65536
    idle_timeout_ms: 30000
    send_queue: 256
    write_timeout_ms: 10000
    max_clients: 64
  max_json_depth: 32
  default_page_size: 50
  max_page_size: 500
  ticket_ttl_s: 30
jobs:
  workers: 1
  queue: 8
  retry_after_s: 5
  shutdown_grace_ms: 10000
webhooks:
  allowed_hosts: []
  allowed_networks: []
  allow_loopback: false
  timeout_ms: 10000
  batch: 16
  poll_ms: 1000
  backoff_initial_s: 5
  backoff_factor: 2
  backoff_max_s: 3600
logging:
  level: info
