# hrc-ros2: the ROS 2 bridge (rmw_zenoh's keys): the cell as ROS 2 topics, hands in from a ROS 2 tracker.
# No `# syntax=` line: it would make BuildKit ask a registry for the frontend.
# The binary is statically linked (glibc with crt-static), so any base works: deploy/build-images.sh
# passes BASE=scratch; with a registry, `docker build` uses Debian for a shell to debug with.
ARG BASE=debian:bookworm-slim
FROM ${BASE}
COPY rootfs/ /
COPY ros2.toml /etc/hrc/ros2.toml
COPY hrc-ros2 /usr/local/bin/hrc-ros2
USER 65534:65534
# Exec form (a scratch image has no shell): the service asks the bus for its own liveliness token.
HEALTHCHECK --interval=2s --timeout=4s --start-period=60s --retries=3 CMD ["/usr/local/bin/hrc-ros2", "--health"]
ENTRYPOINT ["/usr/local/bin/hrc-ros2"]
