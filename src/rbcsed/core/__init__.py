"""The small core every other package uses: units, errors, statistics, file readers, and geometry (the periodic box,
the inside of a closed triangulated surface)."""
