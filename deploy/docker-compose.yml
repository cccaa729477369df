# One mtgp process with its embedded SQLite database on a named volume.
#   docker compose -f deploy/docker-compose.yml up --build
# Changes need a `write` token (reads, predictions and probes stay open); make one with
#   docker compose -f deploy/docker-compose.yml exec mtgp mtgp token create --scope write --name admin
services:
  mtgp:
    build:
      context: ..
      dockerfile: Dockerfile
    image: mtgp:latest
    ports:
      - "8080:8080"
    environment:
      MTGP_ADDR: 0.0.0.0:8080
      MTGP_DATABASE_URL: sqlite:///data/mtgp.db
      MTGP_WORKERS: "2"
      # writes | required; `off` is refused on 0.0.0.0 (see README, "Authentication").
      MTGP_AUTH: writes
      RUST_LOG: info
    volumes:
      - mtgp-data:/data
    stop_grace_period: 30s
    restart: unless-stopped
volumes:
  mtgp-data:
