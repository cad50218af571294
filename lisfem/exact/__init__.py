"""Problems with known answers: the classic builders and independent exact solutions."""
