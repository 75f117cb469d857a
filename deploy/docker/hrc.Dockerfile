# hrc: the CLI, for the router (`hrc cell router`), the simulation clock (`hrc cell clock`) and host-side tools
# (`hrc cell health`, `hrc belief`).
# No `# syntax=` line: it would make BuildKit ask a registry for the frontend.
# The binary is statically linked (glibc with crt-static), so any base works: deploy/build-images.sh
# passes BASE=scratch; with a registry, `docker build` uses Debian for a shell to debug with.
ARG BASE=debian:bookworm-slim
FROM ${BASE}
COPY rootfs/ /
COPY hrc /usr/local/bin/hrc
USER 65534:65534
EXPOSE 7447
ENTRYPOINT ["/usr/local/bin/hrc"]
