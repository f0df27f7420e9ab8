# docker compose -f docker/compose.yaml up --build
services:
  saltus:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: saltus:latest
    ports:
      - "8080:8080"
    volumes:
      - saltus-data:/data
    # Each job runs as a child process with OpenMP threads; give the container the cores.
    environment:
      OMP_NUM_THREADS: "2"
    restart: unless-stopped
    stop_grace_period: 60s   # SIGTERM lets running jobs checkpoint before exit
volumes:
  saltus-data:
