"""Rendering: the visual world, scene decorations, cameras, frames, videos."""
