"""Models: constant velocity, the AVGCN components, and the Social-GAN generator."""
