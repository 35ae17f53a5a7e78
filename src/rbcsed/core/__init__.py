"""The small core every other package uses: units, errors, statistics, file readers."""
