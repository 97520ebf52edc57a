# dmp-planner in two set-ups, chosen by profile (see the README's "Operations" section):
#
#   cp docker/.env.example docker/.env      # then set every value
#   docker compose -f docker/compose.yaml --profile clinic up -d --build
#   docker compose -f docker/compose.yaml --profile central up -d --build
#
# clinic:  one service on the clinic's machine, its SQLite data directory on a volume,
#          streamed continuously by Litestream to an S3-compatible store (MinIO here; point
#          LITESTREAM_ENDPOINT at the real off-site store in production).
# central: several stateless replicas behind nginx, on one PostgreSQL database whose
#          row-level security keeps clinics apart; the schema is applied once by its owner.

# The one image of both set-ups, built from the repository.
x-image: &image
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: dmp-planner:local

name: dmp-planner

services:
  clinic:
    volumes:
      - clinic-data:/data
    environment:
      DMP_ADMIN_KEY: ${DMP_ADMIN_KEY:?set DMP_ADMIN_KEY in docker/.env}
    ports:
      # every interface: the robot's bridge reaches the service over the clinic's network
      - '0.0.0.0:8080:8080'
    restart: unless-stopped
    # SIGTERM, then SIGKILL after this: the service's own shutdown deadline
    # (DMP_SHUTDOWN_TIMEOUT_S, 20 s by default) is shorter, so it abandons the learns still
    # running and closes its databases itself.
    stop_grace_period: 30s
    <<: *image
    profiles: [ clinic ]
    read_only: true

  dmp:
    depends_on:
      schema:
        condition: service_completed_successfully
    environment:
      DMP_ADMIN_KEY: ${DMP_ADMIN_KEY:?set DMP_ADMIN_KEY in docker/.env}
      DMP_DATABASE_URL: postgres://dmp_service:${DMP_SERVICE_PASSWORD:?set DMP_SERVICE_PASSWORD in docker/.env}@postgres:5432/dmp
    command: [ "serve", "--no-migrate" ]
    restart: unless-stopped
    # as for clinic: longer than the service's shutdown deadline
    stop_grace_period: 30s
    <<: *image
    deploy:
      replicas: ${DMP_REPLICAS:-3}
    profiles: [ central ]
    read_only: true
    tmpfs:
      - /data

  litestream:
    image: litestream/litestream:0.5.17
    depends_on:
      clinic:
        condition: service_healthy
      minio-bucket:
        condition: service_completed_successfully
    volumes:
      - clinic-data:/data
      - ./litestream.yml:/etc/litestream.yml:ro
    environment:
      LITESTREAM_ACCESS_KEY_ID: ${MINIO_ROOT_USER:?set MINIO_ROOT_USER in docker/.env}
      LITESTREAM_SECRET_ACCESS_KEY: ${MINIO_ROOT_PASSWORD:?set MINIO_ROOT_PASSWORD in docker/.env}
      LITESTREAM_BUCKET: dmp-backups
      LITESTREAM_ENDPOINT: http://minio:9000
    command: [ "replicate", "-config", "/etc/litestream.yml" ]
    restart: unless-stopped
    # the service's user: what Litestream writes (and restores) into the volume stays the
    # service's to open
    user: '65532:65532'
    profiles: [ clinic ]

  minio:
    image: minio/minio:RELEASE.2025-04-22T22-12-26Z
    volumes:
      - minio-data:/data
    environment:
      MINIO_ROOT_USER: ${MINIO_ROOT_USER:?set MINIO_ROOT_USER in docker/.env}
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD:?set MINIO_ROOT_PASSWORD in docker/.env}
    command: [ "server", "/data", "--console-address", ":9001" ]
    restart: unless-stopped
    healthcheck:
      test: [ "CMD", "mc", "ready", "local" ]
      interval: 5s
      timeout: 5s
      retries: 10
    profiles: [ clinic ]

  minio-bucket:
    image: minio/mc:RELEASE.2025-04-16T18-13-26Z
    depends_on:
      minio:
        condition: service_healthy
    environment:
      MINIO_ROOT_USER: ${MINIO_ROOT_USER:?set MINIO_ROOT_USER in docker/.env}
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD:?set MINIO_ROOT_PASSWORD in docker/.env}
    command:
      - mc alias set backup http://minio:9000 "$$MINIO_ROOT_USER" "$$MINIO_ROOT_PASSWORD" && mc mb --ignore-existing backup/dmp-backups
    entrypoint: [ "/bin/sh", "-c" ]
    profiles: [ clinic ]

  # --- central ----------------------------------------------------------------------------
  postgres:
    image: postgres:17-bookworm
    volumes:
      - postgres-data:/var/lib/postgresql/data
      - ./postgres-init.sh:/docker-entrypoint-initdb.d/10-dmp-roles.sh:ro
    environment:
      POSTGRES_USER: dmp_owner
      POSTGRES_DB: dmp
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in docker/.env}
      DMP_SERVICE_PASSWORD: ${DMP_SERVICE_PASSWORD:?set DMP_SERVICE_PASSWORD in docker/.env}
    restart: unless-stopped
    healthcheck:
      test: [ "CMD", "pg_isready", "--username", "dmp_owner", "--dbname", "dmp" ]
      interval: 5s
      timeout: 5s
      retries: 10
    profiles: [ central ]

  proxy:
    image: nginx:1.27-alpine
    depends_on:
      dmp:
        condition: service_healthy
    volumes:
      - ./nginx.conf:/etc/nginx/nginx.conf:ro
    ports:
      # every interface: the one entry point of the hosted service (TLS terminates in front)
      - '0.0.0.0:80:8080'
    restart: unless-stopped
    profiles: [ central ]
    read_only: true
    tmpfs:
      - /tmp

  schema:
    depends_on:
      postgres:
        condition: service_healthy
    environment:
      DMP_DATABASE_OWNER_URL: postgres://dmp_owner:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in docker/.env}@postgres:5432/dmp
    command: [ "schema" ]
    <<: *image
    profiles: [ central ]

volumes:
  clinic-data:
  minio-data:
  postgres-data:
