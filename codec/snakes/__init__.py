"""Active contours (thesis ch. 2): the potential field, the snake, its geometry and tracking."""
