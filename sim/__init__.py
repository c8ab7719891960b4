"""encsim orchestrator package: flight, frames, camera, rendering, the closed loop, campaigns, CLI."""
