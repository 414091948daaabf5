"""What a person (or a scripted stand-in) gives: previews, suggestions, labels, judgements, demonstrations."""
