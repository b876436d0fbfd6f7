# patrold configuration: every key with its default (docs/configuration.md explains each).
# Installed as /usr/share/doc/patrold/patrold.example.yaml; copy it to
# /etc/patrold/patrold.yaml and change what you need.
listen: "127.0.0.1:8080"
# state_dir: ./var            # default; systemd's $STATE_DIRECTORY (/var/lib/patrold) wins
database:
  file: patrol.db
  readers: 4
  busy_timeout_ms: 5000
  retention_days: 30           # patrol stops older than this lose raw scan, cloud, crops
  max_bytes: 0                 # 0: no cap on the database's data
  min_free_bytes: 1073741824   # keep 1 GiB of room for the database on its disk
hardware:
  mode: sim                   # sim | devices
  sim:
    scene: hardware/sim/scenes/paper_lab.json
    variant: reference          # reference | changed | relit (PUT /api/v1/sim/world switches it)
    seed: 1                     # sensor noise and odometry drift
  acquisition:                  # one stop (paper Sec. VI-B), both modes
    sweep_pans_deg: [-60, 0, 60]
    tilt_from_deg: -40
    tilt_to_deg: 30
    sweep_tilt_speed_deg_s: 10
    image_pans_deg: [-90, -60, -30, 0, 30, 60, 90]
    image_tilt_deg: -5
  # The real devices (mode: devices); docs/configuration.md.
  laser:
    device: /dev/ttyUSB0        # SICK LMS 200; better /dev/serial/by-id/...
    baud: 500000                # 9600 | 19200 | 38400 | 500000 (RS-422)
    fov_deg: 100                # 100 | 180
    resolution_deg: 0.25        # 0.25 (100 deg only) | 0.5 | 1
  pantilt:
    driver: ptu                 # ptu (FLIR / DP) | powercube (Amtec)
    device: /dev/ttyUSB1
    baud: 9600
  camera:
    source: "v4l2:0"            # v4l2:N | v4l2:/dev/videoN | gstreamer:... | rtsp://... | images:/dir/img_%04d.png | "" (none)
    settle_frames: 2
  # calibration: /etc/patrold/calibration.json  # default: built in (the simulated rig's)
  poll_ms: 1000                 # idle probe and reconnection period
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
