"""File handling around the codec: streaming Y4M, atomic outputs and progress display."""
