# A containerised lab: PostgreSQL and the server (migrating on start), production settings.
# Set NXTLAB_SECRET_KEY (32+ characters) in your shell or an .env file before `docker compose up`.
# Session cookies are Secure: serve the port behind HTTPS (browsers also accept them from
# http://localhost).
#
# `docker compose --profile demo up` adds the demo course and its 15 simulated stations. The demo
# creates well-known logins (instructor/instructor, student1/student …): never on a lab server.
x-nxtlab-env: &nxtlab-env
  NXTLAB_ENVIRONMENT: production
  NXTLAB_DATABASE_URL: postgresql+psycopg://nxtlab:nxtlab@postgres:5432/nxtlab
  NXTLAB_SECRET_KEY: ${NXTLAB_SECRET_KEY:?set NXTLAB_SECRET_KEY to a long random string}
  NXTLAB_SECURE_COOKIES: "true"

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

  server:
    build: .
    environment: *nxtlab-env
    command: ["sh", "-c", "nxtlab db upgrade && exec nxtlab serve --host 0.0.0.0 --port 8000"]
    ports:
      - "8000:8000"
    depends_on:
      postgres:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/login')"]
      interval: 2s
      timeout: 5s
      retries: 30

  stations:
    profiles: [demo]
    build: .
    environment: *nxtlab-env
    # Demo only: seeds the demo course if missing, issues fresh tokens for its 15 stations, runs their agents.
    command:
      - sh
      - -c
      - >-
        nxtlab seed --stations-file /tmp/stations.json &&
        exec nxtlab agent --server ws://server:8000 --stations-file /tmp/stations.json
    depends_on:
      server:
        condition: service_healthy

volumes:
  pgdata:
