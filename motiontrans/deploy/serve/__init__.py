"""The server side of deployment: the loaded policy behind the contract's protocol
(``motiontrans serve-policy``) or in-process behind the robot side's ``PolicyLink``."""
