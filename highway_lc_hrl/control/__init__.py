"""Pure control math: quintic references and Pure Pursuit. No highway-env import here."""
