# Runs bleedsim-server on port 8080 with its sessions and uploads kept in a named volume.
#   docker compose -f docker/compose.yaml up --build
services:
  bleedsim:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: bleedsim
    ports:
      - "8080:8080"
    volumes:
      - bleedsim-data:/data
    restart: unless-stopped

volumes:
  bleedsim-data:
