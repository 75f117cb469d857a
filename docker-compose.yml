# The simulated cell as a lab lays it out, on one machine: a router, the four services and the
# simulation clock, each its own container, images built here (deploy/build-images.sh; no registry).
#
#   cargo run --release -- credentials && deploy/build-images.sh
#   export HRC_UID=$(id -u) HRC_GID=$(id -g)   # who owns deploy/secrets/: the containers run as them
#   docker compose up -d --wait      # (docker-compose up -d with compose v1)
#   export HRC_CONNECT=tcp/127.0.0.1:7447 HRC_USER=operator HRC_PASSWORD_FILE=deploy/secrets/operator.password
#   cargo run --release -- health --all
#   cargo run --release -- belief
#   docker compose up -d recorder    # record the cell into the `recordings` volume (profile record)
#   docker compose stop recorder     # finishes the file (SIGTERM); docker cp gets it out
#   docker compose up -d ros2        # the ROS 2 bridge (profile ros2): docs/ros2.md
#   docker compose down -v
#
# Every client authenticates to the router (user and password, deploy/secrets/, made by
# `hrc credentials`) and may put only on its own keys (deploy/zenoh/router.json5).
#
# The secrets are 0600, their owner's only. Compose mounts a file secret as it is on the host
# (compose v1 and v2 ignore a file secret's uid, gid and mode), so every container runs as the
# secrets' owner, HRC_UID:HRC_GID (compose refuses to start without them), with every capability
# dropped: even as uid 0 it then reads only files it owns, and cannot gain privileges.
#
# Two networks mirror the lab: `cell` is the arm's machine (arm driver, perception beside the
# tracker), `compute` the inference machine (intent, planner); only the router is on both, so every
# message between them crosses it. Variables: HRC_SPEED (simulated seconds per wall second, default
# 1), HRC_ROUTER_PORT (host port on 127.0.0.1, default 7447), HRC_ALGORITHM (hindsight,
# predict_then_act or control), HRC_PARTICIPANT, HRC_SEED, RUST_LOG.

x-private: &private
  user: "${HRC_UID:?export HRC_UID=$(id -u) HRC_GID=$(id -g), the owner of deploy/secrets}:${HRC_GID:?export HRC_GID=$(id -g)}"
  cap_drop: [ALL]
  security_opt: ["no-new-privileges:true"]

x-client: &client
  <<: *private
  pull_policy: never
  restart: unless-stopped
  # Inside a container cut off its network every name lookup would block 10 s; fail in 1 s instead.
  dns_opt: ["timeout:1", "attempts:1"]
  volumes:
    - ./deploy/zenoh/client.json5:/etc/hrc/zenoh.json5:ro
  depends_on:
    router:
      condition: service_healthy

x-env: &env
  HRC_ZENOH_CONFIG: /etc/hrc/zenoh.json5
  # Each service authenticates as HRC_USER, its password a compose secret mounted here.
  HRC_PASSWORD_FILE: /run/secrets/hrc-password
  HRC_CELL: ${HRC_CELL:-cell1}
  HRC_SIM_CLOCK: "true"
  RUST_LOG: ${RUST_LOG:-info}

services:
  router:
    <<: *private
    image: hrc:local
    pull_policy: never
    restart: unless-stopped
    command: ["cell", "router", "--config", "/etc/hrc/router.json5"]
    volumes:
      - ./deploy/zenoh/router.json5:/etc/hrc/router.json5:ro
    secrets:
      - source: router-credentials
        target: hrc-credentials
      - source: observer-password
        target: hrc-password
    environment:
      RUST_LOG: ${RUST_LOG:-info}
      # For the health check, which reads as the observer.
      HRC_USER: observer
      HRC_PASSWORD_FILE: /run/secrets/hrc-password
    ports:
      - "127.0.0.1:${HRC_ROUTER_PORT:-7447}:7447"
    networks: [cell, compute]
    healthcheck:
      test: ["CMD", "/usr/local/bin/hrc", "cell", "health", "--connect", "tcp/127.0.0.1:7447"]
      interval: 2s
      timeout: 4s
      retries: 3
      start_period: 30s

  clock:
    <<: *client
    image: hrc:local
    command: ["cell", "clock"]
    hostname: clock
    environment:
      <<: *env
      HRC_USER: clock
      HRC_SPEED: ${HRC_SPEED:-1}
    networks: [cell]
    secrets:
      - source: clock-password
        target: hrc-password

  arm-driver:
    <<: *client
    image: hrc-arm-driver:local
    hostname: arm-driver
    environment:
      <<: *env
      HRC_USER: arm-driver
      # The e-stop's latch, kept across restarts of this container (docs/safety.md).
      HRC_LATCH_FILE: /var/lib/hrc/latch.json
      # The simulated arm starts released; a real arm's driver always waits for `hrc resume`
      # (the flag is refused with --backend ros2). A latched or reset e-stop holds either way.
      HRC_START_RESUMED: ${HRC_START_RESUMED:-true}
      # A missing latch file starts latched unless this says it is the first start: true for the
      # simulated cell, whose volume is new on `up`; a lab's real arm sets it once, by hand.
      HRC_FIRST_START: ${HRC_FIRST_START:-true}
    volumes:
      - ./deploy/zenoh/client.json5:/etc/hrc/zenoh.json5:ro
      - arm-latch:/var/lib/hrc
    secrets:
      - source: arm-driver-password
        target: hrc-password
    networks: [cell]

  perception:
    <<: *client
    image: hrc-perception:local
    hostname: perception
    command: ["--source", "sim", "--participant", "${HRC_PARTICIPANT:-1}", "--seed", "${HRC_SEED:-1}"]
    environment:
      <<: *env
      HRC_USER: perception
    secrets:
      - source: perception-password
        target: hrc-password
    networks: [cell]

  intent:
    <<: *client
    image: hrc-intent:local
    hostname: intent
    environment:
      <<: *env
      HRC_USER: intent
    secrets:
      - source: intent-password
        target: hrc-password
    networks: [compute]

  planner:
    <<: *client
    image: hrc-planner:local
    hostname: planner
    command: ["--algorithm", "${HRC_ALGORITHM:-hindsight}", "--seed", "${HRC_SEED:-1}"]
    environment:
      <<: *env
      HRC_USER: planner
    secrets:
      - source: planner-password
        target: hrc-password
    networks: [compute]

  # Everything of the cell, and its liveliness, into an MCAP file per start in the `recordings`
  # volume, as the read-only observer. Not part of a plain `up`: name it, or `--profile record`.
  # SIGTERM (docker stop) finishes the file; one killed outright is readable to its last second.
  recorder:
    <<: *client
    image: hrc:local
    profiles: [record]
    restart: "no"
    command: ["data", "record", "--out", "/recordings"]
    hostname: recorder
    environment:
      <<: *env
      HRC_USER: observer
    volumes:
      - ./deploy/zenoh/client.json5:/etc/hrc/zenoh.json5:ro
      - recordings:/recordings
    secrets:
      - source: observer-password
        target: hrc-password
    networks: [cell]
    stop_grace_period: 30s

  # The ROS 2 bridge (hrc-ros2): the cell as ROS 2 topics on rmw_zenoh's keys, and hands in from a
  # ROS 2 tracker, as the `ros2` user. Not part of a plain `up`: name it, or `--profile ros2`. A ROS 2
  # node joins the same router with deploy/ros2/rmw_zenoh_session.json5 (docs/ros2.md).
  ros2:
    <<: *client
    image: hrc-ros2:local
    profiles: [ros2]
    hostname: ros2
    command: ["--ros2-config", "/etc/hrc/ros2.toml"]
    environment:
      <<: *env
      HRC_USER: ros2
    volumes:
      - ./deploy/zenoh/client.json5:/etc/hrc/zenoh.json5:ro
      - ./deploy/ros2/ros2.toml:/etc/hrc/ros2.toml:ro
    secrets:
      - source: ros2-password
        target: hrc-password
    networks: [cell]

networks:
  cell: {}
  compute: {}

volumes:
  recordings: {}
  arm-latch: {}

# Made by `hrc credentials` (git ignores deploy/secrets/).
secrets:
  router-credentials: { file: ./deploy/secrets/credentials.txt }
  observer-password: { file: ./deploy/secrets/observer.password }
  clock-password: { file: ./deploy/secrets/clock.password }
  arm-driver-password: { file: ./deploy/secrets/arm-driver.password }
  perception-password: { file: ./deploy/secrets/perception.password }
  intent-password: { file: ./deploy/secrets/intent.password }
  planner-password: { file: ./deploy/secrets/planner.password }
  ros2-password: { file: ./deploy/secrets/ros2.password }
