# A containerised lab of three server processes behind nginx, production settings: PostgreSQL
# (the one source of truth), Redis (the bus between the processes), a one-shot `migrate`, the
# servers server1, server2 and server3, and nginx in front of them on port 8000.
# Set NXTLAB_SECRET_KEY (32+ characters) in your shell or an .env file before `docker compose up`:
# every server signs and reads the same session cookies with it.
# Session cookies are Secure: serve the port behind HTTPS (browsers also accept them from
# http://localhost).
#
# `docker compose --profile demo up` adds the demo course and its 15 simulated stations, which
# connect through nginx as lab PCs would. The demo creates well-known logins
# (instructor/instructor, student1/student …): never on a lab server.
#
# The replicas are three services rather than one with `deploy: replicas: 3`: each has a name of
# its own for nginx's upstream (deploy/nginx/nxtlab-cluster.conf lists server1..3) and a
# healthcheck nginx waits for, and `docker compose logs server2` shows one process. A fourth is
# one more service here and one more line there.
x-nxtlab-env: &nxtlab-env
  NXTLAB_ENVIRONMENT: production
  NXTLAB_DATABASE_URL: postgresql+psycopg://nxtlab:nxtlab@postgres:5432/nxtlab
  NXTLAB_REDIS_URL: redis://redis:6379/0
  NXTLAB_SECRET_KEY: ${NXTLAB_SECRET_KEY:?set NXTLAB_SECRET_KEY to a long random string}
  NXTLAB_SECURE_COOKIES: "true"

x-nxtlab-server: &nxtlab-server
  build: .
  environment:
    <<: *nxtlab-env
    # The client's address and scheme come from nginx's X-Forwarded-* headers (the login
    # throttle counts addresses). Only nginx publishes a port: the servers are reachable from
    # this project's own containers only.
    FORWARDED_ALLOW_IPS: "*"
  command: ["nxtlab", "serve", "--host", "0.0.0.0", "--port", "8000"]
  depends_on:
    migrate:
      condition: service_completed_successfully
    postgres:
      condition: service_healthy
    redis:
      condition: service_healthy
  healthcheck:
    # 200 also when Redis is away ("degraded": the process keeps serving); 503 without the database.
    test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz')"]
    interval: 2s
    timeout: 5s
    retries: 30
  restart: unless-stopped

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: nxtlab
      POSTGRES_PASSWORD: nxtlab
      POSTGRES_DB: nxtlab
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U nxtlab -d nxtlab"]
      interval: 2s
      timeout: 5s
      retries: 30

  redis:
    image: redis:7
    # Live data only (frames, control, wake-ups; a run's stream expires after the run): nothing
    # to keep on disk. What is stored is in PostgreSQL.
    command: ["redis-server", "--save", "", "--appendonly", "no"]
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 2s
      timeout: 5s
      retries: 30

  # Migrations run once, here, before any server starts: three servers migrating at once would race.
  migrate:
    build: .
    environment: *nxtlab-env
    command: ["nxtlab", "db", "upgrade"]
    depends_on:
      postgres:
        condition: service_healthy

  server1: *nxtlab-server
  server2: *nxtlab-server
  server3: *nxtlab-server

  nginx:
    image: nginx:1.28  # the official image's stable branch, on Debian (curl for the healthcheck)
    volumes:
      # As the image's default site, which it replaces: the image's own would otherwise answer
      # requests for `localhost` with its welcome page.
      - ./deploy/nginx/nxtlab-cluster.conf:/etc/nginx/conf.d/default.conf:ro
    ports:
      - "8000:80"
    depends_on:
      server1:
        condition: service_healthy
      server2:
        condition: service_healthy
      server3:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "curl", "-fsS", "-o", "/dev/null", "http://127.0.0.1/healthz"]
      interval: 2s
      timeout: 5s
      retries: 30
    restart: unless-stopped

  stations:
    profiles: [demo]
    build: .
    environment: *nxtlab-env
    # Demo only: seeds the demo course if missing, issues fresh tokens for its 15 stations, runs
    # their agents, each filming its simulated motor with a virtual camera. They connect through
    # nginx, so each may land on any server.
    command:
      - sh
      - -c
      - >-
        nxtlab seed --stations-file /tmp/stations.json &&
        exec nxtlab agent --server ws://nginx:80 --stations-file /tmp/stations.json --camera virtual
    depends_on:
      migrate:
        condition: service_completed_successfully
      nginx:
        condition: service_healthy

volumes:
  pgdata:
