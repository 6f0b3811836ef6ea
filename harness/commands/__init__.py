"""One module per rtbench verb: add_arguments(parser) and run(args) -> exit code (inputs.py: shared argument checks)."""
