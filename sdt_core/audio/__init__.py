"""Speech audio for the model: its sample rate (``rate``), decoding any file to it as mono (``decode``) and the mel
front-end (``mel``)."""
