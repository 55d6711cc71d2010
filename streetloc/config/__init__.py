"""Configuration: the typed ``params.yaml`` schema, the robustness variant names and the named
weather and light conditions (figures only, no physics)."""
