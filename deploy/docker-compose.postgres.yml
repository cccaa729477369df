# mtgp scaled out on PostgreSQL: two `serve` replicas behind one load balancer, one `worker`
# process training what they queue, one database (README, "Scale out").
#   docker compose -f deploy/docker-compose.postgres.yml up --build --scale worker=2
# The load balancer answers on http://localhost:8080 and spreads requests over both replicas.
# Changes need a `write` token (reads, predictions and probes stay open); make one with
#   docker compose -f deploy/docker-compose.postgres.yml exec serve-a mtgp token create --scope write --name admin
# A token made (or revoked) through any process holds on every replica.
x-mtgp: &mtgp
  build:
    context: ..
    dockerfile: Dockerfile
  image: mtgp:latest
  restart: unless-stopped
  stop_grace_period: 30s
  depends_on:
    postgres:
      condition: service_healthy
  environment: &mtgp-env
    MTGP_DATABASE_URL: postgres://mtgp:${MTGP_DB_PASSWORD:-mtgp}@postgres:5432/mtgp
    MTGP_ADDR: 0.0.0.0:8080
    # writes | required; `off` is refused on 0.0.0.0 (see README, "Authentication").
    MTGP_AUTH: writes
    RUST_LOG: info

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: mtgp
      POSTGRES_PASSWORD: ${MTGP_DB_PASSWORD:-mtgp}
      POSTGRES_DB: mtgp
    volumes:
      - mtgp-postgres:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U mtgp -d mtgp"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  # The API replicas train nothing themselves (`--workers 0`): the workers do.
  serve-a:
    <<: *mtgp
    command: ["serve", "--log-format", "json", "--workers", "0"]
  serve-b:
    <<: *mtgp
    command: ["serve", "--log-format", "json", "--workers", "0"]

  worker:
    <<: *mtgp
    command: ["worker", "--log-format", "json"]
    environment:
      <<: *mtgp-env
      MTGP_WORKERS: "2"
    healthcheck:
      disable: true

  # One address for both replicas, round robin; a replica that fails is skipped.
  balancer:
    image: nginx:1.27-alpine
    depends_on: [serve-a, serve-b]
    ports:
      - "8080:8080"
    configs:
      - source: balancer
        target: /etc/nginx/conf.d/default.conf
    restart: unless-stopped

configs:
  balancer:
    content: |
      upstream mtgp {
        server serve-a:8080 max_fails=1 fail_timeout=5s;
        server serve-b:8080 max_fails=1 fail_timeout=5s;
      }
      server {
        listen 8080;
        client_max_body_size 64m;
        location / {
          proxy_pass http://mtgp;
          proxy_set_header Host $$host;
          proxy_set_header X-Request-Id $$request_id;
          proxy_next_upstream error timeout http_503;
        }
      }

volumes:
  mtgp-postgres:
