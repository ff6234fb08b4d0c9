# The rumbo stack on one Docker host: five containers from one image, found by name
# (rumbo-planner, rumbo-trajectory, ...). The configuration files are the Kubernetes
# base's (deploy/k8s/base/config), except the gateway's (tokens from the environment).
# From the repository's root:
#   docker build -f deploy/compose/Dockerfile -t rumbo:0.1.0 .
#   docker compose -p rumbo -f deploy/compose/compose.yaml up -d
#   target/release/rumbo status        # the ports are published on 127.0.0.1 only
# Not run here (no Docker engine in the sandbox where it was written): see deploy/README.md.

x-hardening: &hardening
  image: rumbo:0.1.0
  # Built beforehand with deploy/compose/Dockerfile (see the top); never pulled.
  pull_policy: never
  user: "65532:65532"
  read_only: true
  cap_drop: [ALL]
  security_opt: ["no-new-privileges:true"]
  tmpfs: ["/tmp:size=16m"]
  restart: on-failure
  stop_signal: SIGTERM
  stop_grace_period: 10s

services:
  rumbo-planner:
    <<: *hardening
    command: ["/usr/local/bin/rumbo-planner", "--config", "/etc/rumbo/planner.toml"]
    env_file: [tokens/planner.env]
    volumes:
      - ../k8s/base/config/planner.toml:/etc/rumbo/planner.toml:ro
      - maps:/var/lib/rumbo/maps
    ports: ["127.0.0.1:50051:50051"]
    depends_on: [rumbo-trajectory, rumbo-controller, rumbo-gateway]

  rumbo-trajectory:
    <<: *hardening
    command: ["/usr/local/bin/rumbo-trajectory", "--config", "/etc/rumbo/trajectory.toml"]
    volumes:
      - ../k8s/base/config/trajectory.toml:/etc/rumbo/trajectory.toml:ro
    ports: ["127.0.0.1:50052:50052"]

  rumbo-controller:
    <<: *hardening
    command: ["/usr/local/bin/rumbo-controller", "--config", "/etc/rumbo/controller.toml"]
    env_file: [tokens/controller.env]
    environment:
      RUMBO_CONTROLLER_HOLDER: rumbo-controller-compose
    volumes:
      - ../k8s/base/config/controller.toml:/etc/rumbo/controller.toml:ro
    ports: ["127.0.0.1:50053:50053"]
    depends_on: [rumbo-gateway]

  rumbo-gateway:
    <<: *hardening
    command: ["/usr/local/bin/rumbo-gateway", "--config", "/etc/rumbo/gateway.toml"]
    env_file: [tokens/planner.env, tokens/controller.env]
    volumes:
      - ./config/gateway.toml:/etc/rumbo/gateway.toml:ro
    ports: ["127.0.0.1:50054:50054"]
    # The gateway reconnects to the simulator by itself; this only orders the first start.
    depends_on: [rumbo-simulator]

  rumbo-simulator:
    <<: *hardening
    command: ["/usr/local/bin/rumbo-simulator", "--config", "/etc/rumbo/simulator.toml"]
    volumes:
      - ../k8s/base/config/simulator.toml:/etc/rumbo/simulator.toml:ro
    ports: ["127.0.0.1:50055:50055"]

volumes:
  maps: {}
