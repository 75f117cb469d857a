# The simulated cell as a lab lays it out, on one machine: a router, the four services and the
# simulation clock, each its own container, images built here (deploy/build-images.sh; no registry).
#
#   deploy/build-images.sh && docker compose up -d --wait      # (docker-compose up -d with compose v1)
#   cargo run --release -- health --connect tcp/127.0.0.1:7447 --all
#   cargo run --release -- belief --connect tcp/127.0.0.1:7447
#   docker compose down -v
#
# Two networks mirror the lab: `cell` is the arm's machine (arm driver, perception beside the
# tracker), `compute` the inference machine (intent, planner); only the router is on both, so every
# message between them crosses it. Variables: HRC_SPEED (simulated seconds per wall second, default
# 1), HRC_ROUTER_PORT (host port on 127.0.0.1, default 7447), HRC_ALGORITHM (hindsight,
# predict_then_act or control), HRC_PARTICIPANT, HRC_SEED, RUST_LOG.

x-client: &client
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
  HRC_CELL: ${HRC_CELL:-cell1}
  HRC_SIM_CLOCK: "true"
  RUST_LOG: ${RUST_LOG:-info}

services:
  router:
    image: hrc:local
    pull_policy: never
    restart: unless-stopped
    command: ["router", "--config", "/etc/hrc/router.json5"]
    volumes:
      - ./deploy/zenoh/router.json5:/etc/hrc/router.json5:ro
    environment:
      RUST_LOG: ${RUST_LOG:-info}
    ports:
      - "127.0.0.1:${HRC_ROUTER_PORT:-7447}:7447"
    networks: [cell, compute]
    healthcheck:
      test: ["CMD", "/usr/local/bin/hrc", "health", "--connect", "tcp/127.0.0.1:7447"]
      interval: 2s
      timeout: 4s
      retries: 3
      start_period: 30s

  clock:
    <<: *client
    image: hrc:local
    command: ["clock"]
    hostname: clock
    environment:
      <<: *env
      HRC_SPEED: ${HRC_SPEED:-1}
    networks: [cell]

  arm-driver:
    <<: *client
    image: hrc-arm-driver:local
    hostname: arm-driver
    environment: *env
    networks: [cell]

  perception:
    <<: *client
    image: hrc-perception:local
    hostname: perception
    command: ["--source", "sim", "--participant", "${HRC_PARTICIPANT:-1}", "--seed", "${HRC_SEED:-1}"]
    environment: *env
    networks: [cell]

  intent:
    <<: *client
    image: hrc-intent:local
    hostname: intent
    environment: *env
    networks: [compute]

  planner:
    <<: *client
    image: hrc-planner:local
    hostname: planner
    command: ["--algorithm", "${HRC_ALGORITHM:-hindsight}", "--seed", "${HRC_SEED:-1}"]
    environment: *env
    networks: [compute]

networks:
  cell: {}
  compute: {}
