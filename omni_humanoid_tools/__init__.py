"""omni_humanoid tools: recorder, bag I/O, analysis and the harness CLI."""
