"""What a person looks at: figures of merit, figures from recordings, the scene."""
