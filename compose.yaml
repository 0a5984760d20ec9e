# A quadteam team in containers: `docker compose up --scale agent=2` (README, "Deployment").
#
# Every service runs the project's own image. The containers reach each other only through the router: each
# process is a Zenoh client of tcp/router:7447 (multicast does not cross a bridge network).
#
# Settings, from the environment or an .env file beside this file:
#   SCENARIO   a built-in scenario name, or a file under /scenarios (default: push_line)
#   SCENARIOS  host folder mounted read-only at /scenarios, for your own scenario files (default: ./scenarios)
#   RESULTS    host folder that receives run.mcap and metrics.json (default: ./results)
#   NAMESPACE  Zenoh key prefix of the team (default: quadteam)
#   ROUTER_PORT host port the router is published on, so processes outside compose can join (default: 7447)
#   ZENOH_SECRETS host folder with credentials.txt (the router's user:password dictionary) and team.password
#              (the team's password); make it with scripts/make_secrets.sh (default: ./deploy/secrets)
#
# The router authenticates every client (Zenoh user/password) and its access control lets only the user "team"
# publish, and only under the namespace: a client without the password cannot connect (README, "Security").
#
# The coordinator computes the team's push forces; the simulator waits for it and for the recorder.
# Agents run `--id auto`: each replica drives the first robot of the scenario that no other agent holds; one
# that finds every robot held (scaled up beyond the scenario, or after the start) joins as an extra robot.

x-quadteam: &quadteam
  image: localhost/quadteam:latest   # built once, by the router service
  init: true           # a real PID 1: signals reach the process, zombies are reaped
  stop_grace_period: 5s

# the processes of the team: Zenoh clients of the router, which wait for it however long it takes to come up
x-client: &client
  <<: *quadteam
  environment:
    ZENOH_CONFIG: /opt/quadteam/deploy/zenoh-client.json5
    QUADTEAM_ZENOH_USER: team
    QUADTEAM_ZENOH_PASSWORD_FILE: /run/quadteam/team.password
  depends_on:
    - router

services:
  router:
    <<: *quadteam
    build: .
    command: ["quadteam", "router", "--listen", "tcp/0.0.0.0:7447", "--credentials", "/run/quadteam/credentials.txt",
              "--member", "team", "--namespace", "${NAMESPACE:-quadteam}"]
    volumes:
      - "${ZENOH_SECRETS:-./deploy/secrets}/credentials.txt:/run/quadteam/credentials.txt:ro"
    ports:
      - "${ROUTER_PORT:-7447}:7447"
    healthcheck:           # for `docker compose ps`; the clients do not wait on it, they retry
      test: ["CMD", "python", "-c", "import socket; socket.create_connection(('127.0.0.1', 7447), 1).close()"]
      interval: 2s
      timeout: 2s
      retries: 15
    restart: unless-stopped

  recorder:
    <<: *client
    command: ["quadteam", "record", "${SCENARIO:-push_line}", "--out", "/results",
              "--mode", "client", "--connect", "tcp/router:7447", "--namespace", "${NAMESPACE:-quadteam}"]
    volumes:
      - "${RESULTS:-./results}:/results"
      - "${SCENARIOS:-./scenarios}:/scenarios:ro"
      - "${ZENOH_SECRETS:-./deploy/secrets}/team.password:/run/quadteam/team.password:ro"
    restart: on-failure:3

  simulator:
    <<: *client
    command: ["quadteam", "sim", "${SCENARIO:-push_line}", "--expect", "recorder", "--expect", "coordinator",
              "--mode", "client", "--connect", "tcp/router:7447", "--namespace", "${NAMESPACE:-quadteam}"]
    volumes:
      - "${SCENARIOS:-./scenarios}:/scenarios:ro"
      - "${ZENOH_SECRETS:-./deploy/secrets}/team.password:/run/quadteam/team.password:ro"
    # a run is done once: no restart

  coordinator:
    <<: *client
    command: ["quadteam", "coordinator", "${SCENARIO:-push_line}",
              "--mode", "client", "--connect", "tcp/router:7447", "--namespace", "${NAMESPACE:-quadteam}"]
    volumes:
      - "${SCENARIOS:-./scenarios}:/scenarios:ro"
      - "${ZENOH_SECRETS:-./deploy/secrets}/team.password:/run/quadteam/team.password:ro"
    restart: on-failure:3

  agent:
    <<: *client
    command: ["quadteam", "agent", "--id", "auto", "--scenario", "${SCENARIO:-push_line}",
              "--robot", "${ROBOT:-pusher}", "--mode", "client", "--connect", "tcp/router:7447", "--namespace", "${NAMESPACE:-quadteam}"]
    volumes:
      - "${SCENARIOS:-./scenarios}:/scenarios:ro"
      - "${ZENOH_SECRETS:-./deploy/secrets}/team.password:/run/quadteam/team.password:ro"
    # a replica that finds no simulator to join exits 1: give up after a few tries
    restart: on-failure:3
