"""What every layer uses: the error users see, number and text checks, files, seeds, intervals."""
