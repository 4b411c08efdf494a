"""From a model and speech to a take: template choice, windowed generation, and the one ``generate_file`` call."""
