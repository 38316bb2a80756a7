"""The peer harness behind ``fc-report --compare``: the waveform codecs run through ffmpeg, fc's
own sweep, envelopes, Bjøntegaard deltas, plots, strips and the clip variants the research tools
measure on.  It needs the ``[report]`` extra (matplotlib, torch and vmaf-torch) and ffmpeg;
only the CLI, tools/ and tests import it."""
