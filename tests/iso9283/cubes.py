"""Test cubes the command-line tests give with ``--cube`` / ``--region cube:`` where the test is not
about finding one (the search, :func:`kincal.iso9283.plan.largest_cube`, takes 2-3 s on the TX60 and
has tests of its own)."""

# largest_cube(load_robot("staubli-tx60")) (floor at the base plane): centre to 0.1 mm, side rounded down
TX60_CUBE = "-78.7,198.0,676.5,286"
